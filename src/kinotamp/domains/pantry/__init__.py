"""Pantry: the UR5 opens a drawer, takes its groceries out onto a tray, stows the ones on the table
in it, and closes it."""
