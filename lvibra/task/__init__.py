"""The cell's task for any number of arms: the game, its tables, its plays."""
