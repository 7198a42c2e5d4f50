"""Unitree robots through Unitree's own SDK 2 (``quadsbs[unitree]``): the bridge that drives a robot on its
``rt/lowstate`` / ``rt/lowcmd`` topics, and a MuJoCo robot that speaks the same messages (docs/unitree.md).
Nothing else in quadsbs imports the SDK."""
