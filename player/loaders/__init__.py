"""Reading and writing files: the ``player.clip`` JSON clip format."""
