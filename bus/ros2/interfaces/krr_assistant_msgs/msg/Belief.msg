# The dialog manager's belief after a turn (our bus key krr/<robot>/belief).
builtin_interfaces/Time stamp
string task_id                            # the delivery this dialog belongs to
uint32 turn                               # dialog turn, 0 before the first observation
krr_assistant_msgs/SlotValue[] marginals  # every slot's values with their marginals
krr_assistant_msgs/RequestProbability[] top  # most probable joint requests first
float64 entropy                           # entropy of the joint belief, bits
