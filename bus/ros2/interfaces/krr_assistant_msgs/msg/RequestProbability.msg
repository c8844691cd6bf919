# One joint request and its belief probability (nested in Belief).
krr_assistant_msgs/Request request
float64 probability
