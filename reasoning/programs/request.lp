% The current service request as three random attributes (curr_item, curr_room, curr_person);
% serve(I,R,P) is fulfilled when it matches req(I,R,P).

&random { curr_person(P) : person(P) }.
&random { curr_item(I) : item(I) }.
&random { curr_room(R) : room(R) }.

% Human knowledge: people prefer deliveries to their own office. The strength is a design choice
% (not learned): a person's own office gets 3/5 of the room probability and the other rooms share
% the rest uniformly (with five rooms: 0.6 own, 0.1 each other room). Item and person stay
% uniform, so those marginals are uniform while the joint is not.
&pr { curr_room(R) } = "3/5" :- curr_person(P), office(P, R).

req(I, R, P) :- curr_item(I), curr_room(R), curr_person(P).
