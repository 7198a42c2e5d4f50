# Flat ground at z = 0.
name: flat
kind: flat
