# A delivery request <item, room, person> as knowledge-base symbols.
string item
string room
string person
