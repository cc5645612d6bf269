# Relative paths are taken from the directory the command is started in.
output_root: outputs
data_dir: data
cache_dir: ${paths.data_dir}/cache
