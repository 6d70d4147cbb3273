# The plan point the vehicle should be at now, published by the planner node at the plan's rate.
std_msgs/Header header   # frame_id "track"
string plan_id
uint32 index             # index of the point in the plan
PlanPoint point
