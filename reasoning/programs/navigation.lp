% Human knowledge about navigation (qualitative only: the robot learns the probabilities).
%
% The robot's endogenous state is its cell (sort cell, from the map); a move's outcome is one of
% outcome/1, and its probability depends only on the area of the cell (area/1, from the map),
% the move, and the exogenous factors that affect that area (affects(F, A), from the map).
% These dependencies are what make model construction cheap: one learned outcome distribution
% per (area, values of its factors, move), not one per (cell, move, next cell).

depends(move_outcome, area).
depends(move_outcome, move).
depends(move_outcome, F) :- affects(F, _).

% The elevator area is busy in the morning (which area is "the elevator" is map knowledge).
busy(A, morning) :- elevator(A), factor_value(time, morning).

% A query device: the area and move being asked about are random attributes, so one P-log
% program answers the outcome distribution of every (area, move) pair at once. The learned
% pr-atoms (generated into the state directory) condition move_outcome on them.
&random { at_area(A) : area(A) }.
&random { act_move(M) : move(M) }.
&random { move_outcome(O) : outcome(O) }.

next(A, M, O) :- at_area(A), act_move(M), move_outcome(O).
