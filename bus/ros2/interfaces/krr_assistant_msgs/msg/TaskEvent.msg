# A delivery entered a lifecycle state (krr/<robot>/task).
builtin_interfaces/Time stamp
string task_id        # "-" for an event about no delivery
string state          # dialog, serving, navigating, confirming, returning, interrupted, done, failed, cancelled
bool has_request      # false while still in dialog
krr_assistant_msgs/Request request
float64 progress      # fraction of the delivery done, in [0, 1]
string outcome        # "fulfilled", "not fulfilled", or "" before the end
string message        # one line for a person
