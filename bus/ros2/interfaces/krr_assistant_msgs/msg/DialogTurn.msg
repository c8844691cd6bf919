# One dialog turn: what was heard and what the robot did (krr/<robot>/dialog).
builtin_interfaces/Time stamp
string task_id
uint32 turn
string heard          # raw recognised text, "" when nothing was decoded
float64 confidence    # recogniser confidence in [0, 1]
string observation    # "values", "yes", "no" or "unknown"
string action         # the robot's next dialog action, e.g. "ask_item", "serve"
string utterance      # what the robot says next, "" when nothing
krr_assistant_msgs/SlotValue[] slots  # the heard value of each slot named
