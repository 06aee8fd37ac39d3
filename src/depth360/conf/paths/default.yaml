# Where runs and the built-in data cache go.
output_dir: ${hydra:runtime.output_dir}
cache_dir: ${oc.env:DEPTH360_CACHE,${hydra:runtime.cwd}/data_cache}
