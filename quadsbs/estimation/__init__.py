"""State estimation: the base state a controller needs from the sensors a robot has."""
