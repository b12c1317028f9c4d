# Where the plant's measured weather came from: published once, latched (reliable,
# transient_local, depth 1), on `weather_source` when the plant reads a weather file
# (PlantConfig.weather_file); without one the plant publishes nothing here.

# stamp: step 0's simulated time (0 s); frame_id: the zone.
std_msgs/Header header

# The weather file's name (basename; no path of the machine that ran the plant).
string file

# The sha256 of the file's bytes (lowercase hex), so a reader can check it holds the same file.
string sha256

# The file's day at step 0, as given (MM-DD or YYYY-MM-DD).
string start

# The gains scenario: with_gains or without_gains.
string scenario

# The step length, s.
float64 step_s
