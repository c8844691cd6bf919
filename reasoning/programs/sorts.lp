% Rigid knowledge (the paper's appendix): the sorts that span the space of service requests.
% Users extend exactly this vocabulary with --kb files: item(I), person(P), room(R), office(P, R).
% Rooms must exist on the map; a person has at most one office.

item(coke; coffee; soda).
person(john; bob).
room(room1; room2; room3; room4; room5).

% Human knowledge: who works where.
office(bob, room2).
office(john, room1).

% The robot's navigation actions and the outcome classes of one move (nav.outcomes).
move(up; down; left; right).
outcome(intended; veer_left; veer_right; stay; trapped).
