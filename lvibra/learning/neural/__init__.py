"""The compact (JAX) learners: the cell MDP and the arms' game as jitted arrays, their Q-networks, the one n-step double-DQN core and its two uses, training runs, policy files and figures."""
