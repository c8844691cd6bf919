% Human knowledge about navigation (qualitative only: the robot learns the probabilities).
%
% The robot's endogenous state is its cell (sort cell, from the map); a move's outcome is one of
% outcome/1, and its probability depends only on the area of the cell (area/1, from the map),
% the move, and the values of the exogenous factors that affect that area (affects(F, A), from
% the map). These dependencies are what make model construction cheap: one learned outcome
% distribution per (area, values of its factors, move), not one per (cell, move, next cell).

depends(move_outcome, area).
depends(move_outcome, move).
depends(move_outcome, F) :- affects(F, _).

% The elevator area is busy in the morning (which area is "the elevator" is map knowledge).
busy(A, morning) :- elevator(A), factor_value(time, morning).

% A query device: the area and the move being asked about are random attributes, so one P-log
% program answers the outcome distribution of every (area, move) pair at once.
&random { at_area(A) : area(A) }.
&random { act_move(M) : move(M) }.

% ctx(A, M, Vals): the move M is made in area A while the factors affecting A have the values
% Vals (one constant: the values of the factors sorted by name, joined by "__"; none for an
% area no factor affects). The ctx/3 rules are generated from the map's factors, one per area
% and combination of values (|T|^N per area). Each context has its own outcome attribute (so
% plingo never sums probabilities across contexts while grounding), and the learned pr-atoms (generated into the state directory) give its distribution, e.g.
%   &pr { move_outcome(elevator, up, morning, intended) } = "9/20".
&random { move_outcome(A, M, Vals, O) : outcome(O) } :- ctx(A, M, Vals).

next(A, M, O) :- move_outcome(A, M, _, O).
next_ctx(A, M, Vals, O) :- move_outcome(A, M, Vals, O).

% area_key(A, Vals): the factors affecting A have the values Vals (rules generated with ctx/3);
% with the factors' evidence alone it gives P(Vals | evidence) per area.
