# A complete track plan, published transient-local by the planner node.
std_msgs/Header header   # frame_id "track"
string plan_id           # human-readable id of the plan (file stem + creation time)
string sha256            # SHA-256 (hex) of the plan's canonical point data; see road2track_core.plan
string area_sha256       # SHA-256 (hex) of the test area the plan was made for (road2track_core.area, the plan file's area_sha256); '' = the plan records no area: the paper's 175 m x 70 m rectangle
float64 ts_s             # constant time step between points [s]
PlanPoint[] points
