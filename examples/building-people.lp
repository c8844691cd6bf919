% The building's people (issue 16): 50 people with their offices on
% sim_world/maps/building.toml, and five items. Use it with that map:
%   krr-assistant chat --map sim_world/maps/building.toml --kb examples/building-people.lp
% It adds to the default knowledge base (reasoning/programs/sorts.lp): coke, coffee and soda,
% john (room1) and bob (room2) are the default's and are named again here with the same offices,
% so the file says the whole building by itself; giving them other offices would be an error
% (a person has one office). Rooms 7..26 are shared by two people; the owners of a room share
% the room's owner preference (reasoning/programs/request.lp). farid, priya, yusuf, zainab and
% aoife are not in pocketsphinx's dictionary: it takes their pronunciations from espeak-ng.

item(coke; coffee; soda; tea; water).

person(john; bob; alice; amir; anna; ben; carla; chen; david; dana).
person(elena; emma; farid; fatima; george; grace; hana; hugo; ines; ivan).
person(jack; julia; kai; kenji; laura; leo; lucia; maya; mei; mohammed).
person(nadia; noah; olga; omar; priya; paul; quinn; rosa; ravi; sara).
person(sofia; tariq; tom; uma; victor; wei; yusuf; zoe; zainab; aoife).

office(john, room1). office(bob, room2). office(alice, room3). office(amir, room4). office(anna, room5).
office(ben, room6). office(carla, room7). office(chen, room8). office(david, room9). office(dana, room10).
office(elena, room11). office(emma, room12). office(farid, room13). office(fatima, room14). office(george, room15).
office(grace, room16). office(hana, room17). office(hugo, room18). office(ines, room19). office(ivan, room20).
office(jack, room21). office(julia, room22). office(kai, room23). office(kenji, room24). office(laura, room25).
office(leo, room26). office(lucia, room27). office(maya, room28). office(mei, room29). office(mohammed, room30).
office(nadia, room7). office(noah, room8). office(olga, room9). office(omar, room10). office(priya, room11).
office(paul, room12). office(quinn, room13). office(rosa, room14). office(ravi, room15). office(sara, room16).
office(sofia, room17). office(tariq, room18). office(tom, room19). office(uma, room20). office(victor, room21).
office(wei, room22). office(yusuf, room23). office(zoe, room24). office(zainab, room25). office(aoife, room26).
