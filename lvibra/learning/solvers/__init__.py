"""Who plans without learning: the one-arm optimum (value iteration, the closed form), the arms' exact A* with its bounds, and the rule-based baselines."""
