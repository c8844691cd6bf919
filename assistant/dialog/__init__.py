"""The POMDP dialog manager: model (pomdp), belief update (belief), solver, policy, manager."""
