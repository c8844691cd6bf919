% Rigid knowledge (the paper's appendix): the sorts that span the space of service requests.
% Users extend exactly this vocabulary with --kb files: item(I), person(P), room(R), office(P, R).
% The rooms are the map's (map_room/1, generated from the map file), so a building's rooms need
% no room/1 facts; a room/1 or office/2 fact naming a room the map lacks is an error, and so is a
% person with two offices or declared twice in the --kb files.

item(coke; coffee; soda).
person(john; bob).
room(R) :- map_room(R).

% Human knowledge: who works where.
office(bob, room2).
office(john, room1).

% The robot's navigation actions and the outcome classes of one move (nav.outcomes).
move(up; down; left; right).
outcome(intended; veer_left; veer_right; stay; trapped).
