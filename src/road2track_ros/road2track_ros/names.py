"""Topic and service names shared by the suite's nodes.

Names are relative, so a whole graph can be pushed into a namespace (``--ros-args -r __ns:=/car``)
and any single name remapped (``-r vehicle/state:=/other``). ``/diagnostics`` is absolute, as in
the ROS diagnostics convention.
"""

# Planner
PLAN = 'plan'                      # road2track_interfaces/Plan, transient local
PLAN_PATH = 'plan/path'            # nav_msgs/Path, transient local (visualisation)
PLAN_TARGET = 'plan/target'        # road2track_interfaces/PlanTarget at the plan rate
PLANNER_START = 'planner/start'    # std_srvs/Trigger
PLANNER_STOP = 'planner/stop'      # std_srvs/Trigger

# Vehicle bus (CAN bridge)
VEHICLE_STATE = 'vehicle/state'    # road2track_interfaces/VehicleState, 50 Hz
VEHICLE_ODOMETRY = 'vehicle/odometry'  # nav_msgs/Odometry (track -> base_link), with a pose
VEHICLE_IMU = 'vehicle/imu'        # sensor_msgs/Imu (base_link): specific force, angular rate
CAN_RX = 'can/rx'                  # road2track_interfaces/CanFrame, every frame received
CAN_TX = 'can/tx'                  # road2track_interfaces/CanFrame, every frame sent
BRIDGE_REARM = 'can_bridge/rearm'  # std_srvs/Trigger: clear a latched stop (operator)
BRIDGE_STOP = 'can_bridge/stop'    # std_srvs/Trigger: latch an operator stop

# Simulated vehicle
SIM_TRUTH = 'sim/truth'            # road2track_interfaces/VehicleState, noise-free, 10 Hz

# Motion sickness
MSDV_STATE = 'msdv/state'          # road2track_interfaces/MsdvState
MSDV_RESET = 'msdv/reset'          # std_srvs/Trigger

# Experimenter input
MISC_RATING = 'misc/rating'        # road2track_interfaces/MiscRating (accepted ratings)
MISC_KEYPAD = 'misc/keypad'        # road2track_interfaces/MiscRating from the CAN keypad
MISC_PROMPT = 'misc/prompt'        # road2track_interfaces/MiscPrompt
MISC_SUBMIT = 'misc/submit'        # road2track_interfaces/SubmitMisc (service)
NDRT_COUNT = 'misc/ndrt'           # road2track_interfaces/NdrtCount
MISC_COUNT_NDRT = 'misc/count_ndrt'  # std_srvs/Trigger: count one NDRT event (service)
SESSION = 'session'                # road2track_interfaces/SessionInfo, transient local
MISC_HEARTBEAT = 'misc/heartbeat'  # road2track_interfaces/SessionInfo every 0.2 s: the logger
#                                    applies the stop rule (the bridge drives only while it beats)

# Run control
ABORT = 'abort'                    # road2track_interfaces/Abort

DIAGNOSTICS = '/diagnostics'       # diagnostic_msgs/DiagnosticArray
