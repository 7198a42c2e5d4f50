#!/usr/bin/env bash
# The CUDA check, one prepared command: scripts/gpu_check.sh [OUT]   (OUT: $OUT, else ./gpu_check)
#
# On a machine with an NVIDIA GPU: a CUDA build of torch (the one installed if it sees the GPU, else
# pip installs torch from $TORCH_INDEX), this package's dependencies (from the registry, or without a
# network from the wheels in $WHEELS, which scripts/gpu_wheels.py makes small enough to carry), then
#   1. the CUDA tests: CPU and CUDA samplers agree, the AOTInductor packages on CUDA give the eager CUDA
#      solutions, the sampler trots on CUDA eager and compiled (tests named *cuda*);
#   2. the tick benchmark, naive at K = 1k, 10k, 100k, 1M, N = 12, compiled on cuda and cpu (bench.json),
#      eager on cuda at 10k and 1M (bench_eager.json);
#   3. a 10 s closed-loop episode with device=cuda, naive 100k (episode_metrics.json).
# Each step has its own time limit (the whole within about 8 minutes) and a failing step does not stop
# the next; summary.txt says what each gave. Without a GPU it says so and exits 0.
set -uo pipefail
cd "$(dirname "$0")/.."
out=${1:-${OUT:-gpu_check}}
mkdir -p "$out"
py=${PYTHON:-python3}
if ! command -v nvidia-smi >/dev/null 2>&1 || ! nvidia-smi -L >/dev/null 2>&1; then
    echo "gpu_check: no NVIDIA GPU here (nvidia-smi finds none): nothing to check"
    exit 0
fi
nvidia-smi -L | tee "$out/gpu.txt"
summary() { echo "$*" | tee -a "$out/summary.txt"; }
: >"$out/summary.txt"

if ! "$py" -c "import torch, sys; sys.exit(not torch.cuda.is_available())" 2>/dev/null; then
    "$py" -m pip install -q torch --index-url "${TORCH_INDEX:-https://download.pytorch.org/whl/cu128}" \
        || { summary "install: no CUDA torch (pip failed)"; exit 1; }
fi
if [ -n "${WHEELS:-}" ]; then  # no network: the dependencies from the wheels there (scripts/gpu_wheels.py)
    site=/tmp/quadsbs-site
    "$py" -m pip install -q --no-index --no-deps --no-compile --target "$site" "$WHEELS"/*.whl \
        || summary "install: the wheels in $WHEELS did not install"
    # --target runs no .pth file: the cmeel packages' (Pinocchio's) site-packages goes on the path here
    cmeel=$("$py" -c "import sys; print('lib/python%d.%d/site-packages' % sys.version_info[:2])")
    export PYTHONPATH=$site:$site/cmeel.prefix/$cmeel
else
    "$py" -m pip install -q pytest -e . || summary "install: pip install -e . failed"
fi
export PYTHONPATH=$PWD${PYTHONPATH:+:$PYTHONPATH} OMP_NUM_THREADS=${OMP_NUM_THREADS:-8} PYTHONUNBUFFERED=1
export QUADSBS_KERNEL_CACHE=${QUADSBS_KERNEL_CACHE:-/tmp/quadsbs-kernels}
"$py" -c "import torch; print('torch', torch.__version__, 'cuda', torch.version.cuda, torch.cuda.get_device_name(0))" \
    | tee -a "$out/summary.txt"

# -o addopts=: in this process (the suite's pytest-xdist workers need a plugin not installed here)
timeout 210 "$py" -m pytest -q -o addopts= -k cuda -p no:cacheprovider tests/test_sampling.py tests/test_compiled.py \
    tests/test_closed_loop.py tests/test_config.py >"$out/tests.log" 2>&1
summary "tests (exit $?): $(tail -n 1 "$out/tests.log")"

timeout 270 "$py" -m quadsbs.bench --controllers naive --samples 1000 10000 100000 1000000 --horizons 12 \
    --devices cuda cpu --paths compiled --ticks 50 --warmup 5 --out "$out/bench.json" >"$out/bench.log" 2>&1
summary "bench, compiled (exit $?): table in bench.log"
timeout 60 "$py" -m quadsbs.bench --controllers naive --samples 10000 1000000 --horizons 12 --devices cuda \
    --paths eager --ticks 30 --warmup 5 --out "$out/bench_eager.json" >>"$out/bench.log" 2>&1
summary "bench, eager cuda (exit $?)"

timeout 150 "$py" -m quadsbs.run controller=naive controller.num_samples=100000 device=cuda duration=10 \
    plots=false "hydra.run.dir=/tmp/quadsbs-gpu-episode" >"$out/episode.log" 2>&1
status=$?
cp /tmp/quadsbs-gpu-episode/metrics.json "$out/episode_metrics.json" 2>/dev/null
summary "episode (exit $status): $(grep -m 1 -E 'no fall|fell' "$out/episode.log" || tail -n 1 "$out/episode.log")"
