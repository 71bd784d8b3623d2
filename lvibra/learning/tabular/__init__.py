"""The tabular Q-learning of the paper (one arm) and of the arms' game: options, the loops, their state and checkpoints, training runs and their figures."""
