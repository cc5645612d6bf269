# The LiDAR a dataset was recorded with (mpo_lightning.data.SENSORS): sensor=<preset>, and
# any key overridden as sensor.<key>=<value>; null keeps the preset's value.
# Presets: hdl32e (default, the paper's) hdl64e vlp16 vlp32c os1-32 os1-64 os1-128.
preset: hdl32e
rows: auto          # auto (the ring where a scan has one) | ring | elevation
n_rings: null
fov_up: null        # degrees, top beam (ignored where the preset lists its beams)
fov_down: null      # degrees, bottom beam
beams: null         # beam elevations, top first, where not evenly spaced
n_columns: null     # firings per turn (a scan that says its own is projected on those)
max_range: null     # metres
min_range: null     # metres: closer returns are the vehicle itself
max_intensity: null
height: null        # model input rows: keep 32 for the paper's models
width: null         # model input columns: keep 384
