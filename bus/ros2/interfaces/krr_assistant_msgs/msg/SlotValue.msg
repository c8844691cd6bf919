# One value of one slot and its probability (nested in Belief, DialogTurn).
string slot      # "item", "room" or "person"
string value     # a knowledge-base symbol, e.g. "coke", "room2", "bob"
float64 probability  # marginal probability in [0, 1] (1 in a DialogTurn's heard slots)
