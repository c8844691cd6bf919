% The current service request as three random attributes (curr_item, curr_room, curr_person);
% serve(I,R,P) is fulfilled when it matches req(I,R,P).

&random { curr_item(I) : item(I) }.
&random { curr_room(R) : room(R) }.
&random { curr_person(P) : person(P) }.

% Human knowledge: people prefer deliveries to their own office, so a delivery to a room is most
% likely for the person whose office it is. The strength is a design choice (not learned): the
% owners of the room share 3/5 of the person probability, the others share the rest. Item and
% room are uniform, and with one office per person in each room the person marginal is uniform
% too: every marginal is uniform while the joint is not (as in the paper's Figure 6).
% owner_share(N, S): S is 3/5 split among N owners, as a fraction string (P-log's probabilities
% are constants, so the knowledge base generates these facts for the counts that occur).
owners(R, N) :- room(R), N = #count { P : office(P, R) }, N > 0.
&pr { curr_person(P) } = S :- curr_room(R), office(P, R), owners(R, N), owner_share(N, S).

req(I, R, P) :- curr_item(I), curr_room(R), curr_person(P).
