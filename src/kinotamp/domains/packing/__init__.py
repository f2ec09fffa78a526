"""Packing: the Franka Panda packs boxes of mixed sizes from the table into a walled tray."""
