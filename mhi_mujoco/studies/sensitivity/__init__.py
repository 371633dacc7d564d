"""The Table-2 ratio's sensitivity to each unknown (a tornado), and its first-order interval."""
