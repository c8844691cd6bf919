% The current service request as three random attributes (curr_item, curr_room, curr_person);
% serve(I,R,P) is fulfilled when it matches req(I,R,P).

&random { curr_item(I) : item(I) }.
&random { curr_room(R) : room(R) }.
&random { curr_person(P) : person(P) }.

% Human knowledge: people prefer deliveries to their own office, so a delivery to a room is most
% likely for the person whose office it is. The strength is a design choice (not learned): the
% owner of the room gets 3/5 of the person probability, the others share the rest. Item and room
% are uniform, and with one office per person the person marginal is uniform too: every marginal
% is uniform while the joint is not (as in the paper's Figure 6).
&pr { curr_person(P) } = "3/5" :- curr_room(R), office(P, R).

req(I, R, P) :- curr_item(I), curr_room(R), curr_person(P).
