% Exogenous factors (from the map, e.g. time of day): one random attribute per factor, uniform
% unless a --kb file gives a prior with &pr { curr_factor(F, V) } = "..." .
% What is known about them ("morning or noon") is added as &obs evidence by the query.

&random { curr_factor(F, V) : factor_value(F, V) } :- factor(F).
