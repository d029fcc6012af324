#!/usr/bin/env bash
# The GPU-machine run of the CUDA tests and benchmarks (issue: the CUDA path).
# Usage on the device machine, after railwear and warp are installed (not editable: the tests run with
# python3 -P, so that the checkout's railwear/ folder, which lacks the kernels, does not shadow the installed one):
#   OUT=<folder> COMMIT=<hash> bash benchmarks/gpu_run.sh [GROUP ...]
# Groups (default: all, in this order):
#   solver  CUDA tests, exact-solver profile (per-kernel GPU time), Nsight Compute
#           speed-of-light sample of the product and GMRES kernels, bench_exact
#   cudatests  the CUDA test files only (part of solver)
#   exact   the exact solver's tests, profile (batches up to 1,024), Nsight sample, benchmark
#   suite   the whole test suite, 8 workers, CUDA as Warp's default device
#   stages  bench_geometry, bench_patch, bench_dynamics and the default study,
#           each on cuda:0 and on the host CPU in the same call
#   devstudy / devbatch  the two halves of devices, each inside one device call's 600 s (devstudy runs the
#           default study with its figures off on cuda:0 and on the host CPU at the same time)
#   devices the CUDA tests of every stage, the default study (`railwear run`) on cuda:0 and on the
#           host CPU compared (benchmarks/compare_studies.py), and the batched dynamics on cuda:0
#   devfirst  devstudy, then the batch of devbatch without its tests (what a short lease should run first)
#   devroute  the route example's collective (bench_collective.py, 4 cases) on cuda:0 and the host CPU, then the
#           route example run on to 100,000 km on cuda:0 and on the host CPU at the same time (figures off)
#   devnonhertz  the normal problem's device path (its tests, bench_wear_loop.py --parts normal) and
#           the default study at 10 km with normal = "numerical", tangential = "exact" against
#           hertz + fastsim, both on cuda:0, compared (one device call of at most ~500 s)
# Kernels: a cache built here ahead of time (python3 benchmarks/prebuild_kernels.py CACHE, no GPU needed:
# sm_90 cubins, PTX fallbacks) and unpacked on the device as WARP_CACHE_PATH is loaded instead of compiled
# (NVRTC takes minutes for the dynamics module); a module whose source changed is compiled as usual.
# Each step has its own time limit and log under $OUT; later steps run even
# when an earlier one fails or times out.
set -u
OUT=${OUT:-/tmp/railwear-gpu}
mkdir -p "$OUT"
# a kernel cache built ahead of time (benchmarks/prebuild_kernels.py) is used where WARP_CACHE_PATH names it
export PYTHONUNBUFFERED=1 WARP_CACHE_PATH=${WARP_CACHE_PATH:-/tmp/railwear-warp-cache}
step() {  # step NAME SECONDS CMD...
  local name=$1 lim=$2; shift 2
  echo "=== $name ($(date -u +%H:%M:%S))" | tee -a "$OUT/summary.log"
  timeout "$lim" "$@" > "$OUT/$name.log" 2>&1
  echo "=== $name rc=$? ($(date -u +%H:%M:%S))" | tee -a "$OUT/summary.log"
  tail -4 "$OUT/$name.log" | cut -c1-400 | tee -a "$OUT/summary.log"
}
solver() {
  step profile_exact 200 python3 benchmarks/profile_exact.py --device cuda:0 --batches 64,256,512 --rows 1,2
  step ncu 150 ncu --section SpeedOfLight --launch-skip 176 --launch-count 60 \
    python3 benchmarks/profile_exact.py --device cuda:0 --batches 256 --no-timing --no-warmup
  step bench_exact 200 python3 benchmarks/bench_exact.py --device cuda:0
  cudatests
}
cudatests() {
  step tests 240 python3 -P -m pytest -q -p no:cacheprovider tests/test_cuda.py tests/test_fastsim.py \
    tests/test_wear_power.py tests/test_geometry.py tests/test_exact.py
}
exact() {  # the exact solver alone: its tests, profile, Nsight sample of the march and fields, benchmark
  step tests_exact 200 python3 -P -m pytest -q -p no:cacheprovider tests/test_exact.py tests/test_cuda.py
  step profile_exact 200 python3 benchmarks/profile_exact.py --device cuda:0 --batches 64,256,512,1024
  step ncu_march 120 ncu --section SpeedOfLight -k "regex:precond_march|slip_fields" --launch-count 4 \
    python3 benchmarks/profile_exact.py --device cuda:0 --batches 256 --no-timing --no-warmup
  step bench_exact 200 python3 benchmarks/bench_exact.py --device cuda:0
}
exactlean() {  # the exact solver's tests and profile only (a short device session)
  step tests_exact 200 python3 -P -m pytest -q -p no:cacheprovider tests/test_exact.py tests/test_cuda.py
  step profile_exact 150 python3 benchmarks/profile_exact.py --device cuda:0 --batches 256,512
}
suite() {  # the whole suite with CUDA as Warp's default device (needs dask: pip-install its wheels first)
  step suite 450 python3 -P -m pytest -n 8 -q -p no:cacheprovider tests
}
devices() {  # default study on both devices, batched dynamics, then the CUDA tests of every stage
  step study_cuda 150 python3 -P -m railwear.cli run --device cuda:0 --out /tmp/study_cuda --no-progress
  step study_cpu 150 python3 -P -m railwear.cli run --device cpu --out /tmp/study_cpu --no-progress
  step compare 30 python3 benchmarks/compare_studies.py /tmp/study_cuda/study.h5 /tmp/study_cpu/study.h5
  step batch_cuda 150 python3 benchmarks/bench_dynamics.py --device cuda:0 --time 2 --parts batch,many --batch 1,64,1024 \
    --many 1024 --many-time 10 --speed 153
  step tests_cuda 200 python3 -P -m pytest -q -p no:cacheprovider -k "cuda or device" tests/test_cuda.py \
    tests/test_batch_dynamics.py tests/test_ensemble.py tests/test_geometry.py tests/test_conicity.py \
    tests/test_fastsim.py tests/test_wear_power.py tests/test_curving.py tests/test_exact.py
}
devstudy() {  # the default study on cuda:0 and on the host CPU at the same time (figures off), compared
  local d=/tmp/railwear-devstudy
  mkdir -p "$d"
  python3 -P -m railwear.cli run --print-config | sed -e 's/^figures = true/figures = false/' \
    -e 's/^stage_figures = true/stage_figures = false/' > "$d/default.toml"
  step study_cpu 240 python3 -P -m railwear.cli run "$d/default.toml" --device cpu --out /tmp/study_cpu --no-progress &
  step study_cuda 240 python3 -P -m railwear.cli run "$d/default.toml" --device cuda:0 --out /tmp/study_cuda --no-progress
  wait
  step compare 30 python3 benchmarks/compare_studies.py /tmp/study_cuda/study.h5 /tmp/study_cpu/study.h5
  cp /tmp/study_cuda/timings.json "$OUT/timings_study_cuda.json" 2>/dev/null
  cp /tmp/study_cpu/timings.json "$OUT/timings_study_cpu.json" 2>/dev/null
}
batchcuda() {  # 1,024 trajectories x 10 s with their patches, and the ensemble of 64, on cuda:0
  step batch_cuda 240 python3 benchmarks/bench_dynamics.py --device cuda:0 --parts many,ensemble \
    --many 1024 --many-time 10 --speed 153
}
devfirst() {  # a short lease: the default study on both devices, then the batch of 1,024 trajectories
  devstudy
  batchcuda
}
devbatch() {  # the batched dynamics on cuda:0 and the CUDA tests of every stage (one device call)
  batchcuda
  step tests_cuda 240 python3 -P -m pytest -q -p no:cacheprovider -k "cuda or device" tests/test_cuda.py \
    tests/test_batch_dynamics.py tests/test_ensemble.py tests/test_geometry.py tests/test_conicity.py \
    tests/test_fastsim.py tests/test_wear_power.py tests/test_curving.py tests/test_exact.py
}
stages() {
  step bench_geometry 90 python3 benchmarks/bench_geometry.py --device cuda:0 --numpy-stride 50
  step bench_patch 90 python3 benchmarks/bench_patch.py --device cuda:0
  step dynamics_cuda 90 python3 benchmarks/bench_dynamics.py --device cuda:0
  step dynamics_cpu 90 python3 benchmarks/bench_dynamics.py --device cpu
  step study_cuda 150 python3 benchmarks/bench_study.py --skip-synthetic --no-progress \
    --device cuda:0 --out /tmp/study_cuda
  step study_cpu 150 python3 benchmarks/bench_study.py --skip-synthetic --no-progress \
    --device cpu --out /tmp/study_cpu
}
devroute() {  # issue 17's benchmarks: one wear step of the route collective, and the route study to 100,000 km
  step collective_cuda 90 python3 benchmarks/bench_collective.py --cases 4 --ensemble 0 --device cuda:0
  step collective_cpu 90 python3 benchmarks/bench_collective.py --cases 4 --ensemble 0 --device cpu
  local d=/tmp/railwear-route
  mkdir -p "$d"
  sed -e 's/^distance = .*/distance = 100000.0/' -e 's/^figures = true/figures = false/' \
    -e 's/^stage_figures = false.*/figures = false\nstage_figures = false/' railwear/data/examples/route.toml > "$d/route100k.toml"
  step route_cpu 400 python3 -P -m railwear.cli run "$d/route100k.toml" --device cpu --out "$d/cpu" --overwrite \
    --no-progress &
  step route_cuda 400 python3 -P -m railwear.cli run "$d/route100k.toml" --device cuda:0 --out "$d/cuda" --overwrite \
    --no-progress
  wait
  step compare_route 15 python3 benchmarks/compare_studies.py "$d/cuda/study.h5" "$d/cpu/study.h5"
  cp "$d/cuda/timings.json" "$OUT/timings_route_cuda.json" 2>/dev/null
  cp "$d/cpu/timings.json" "$OUT/timings_route_cpu.json" 2>/dev/null
}
devnonhertz() {  # the non-Hertzian patches on cuda:0: device normal problem, numerical + exact vs hertz + fastsim
  step tests_normal_device 100 python3 -P -m pytest -q -p no:cacheprovider tests/test_normal_device.py
  step bench_normal 100 python3 benchmarks/bench_wear_loop.py --device cuda:0 --parts normal
  local d=/tmp/railwear-nonhertz
  mkdir -p "$d"
  python3 -P -m railwear.cli run --print-config | sed -e 's/^distance = .*/distance = 10.0/' \
    -e 's/^figures = true/figures = false/' -e 's/^stage_figures = true/stage_figures = false/' > "$d/hertz_fastsim.toml"
  sed -e 's/^normal = "hertz"/normal = "numerical"/' -e 's/^tangential = "fastsim"/tangential = "exact"/' \
    "$d/hertz_fastsim.toml" > "$d/numerical_exact.toml"
  step study_hertz_fastsim 50 python3 -P -m railwear.cli run "$d/hertz_fastsim.toml" --device cuda:0 --out "$d/hf" \
    --overwrite --no-progress
  step study_numerical_exact 220 python3 -P -m railwear.cli run "$d/numerical_exact.toml" --device cuda:0 \
    --out "$d/ne" --overwrite --no-progress
  step compare_nonhertz 15 python3 benchmarks/compare_studies.py "$d/hf/study.h5" "$d/ne/study.h5"
  cp "$d/hf/timings.json" "$OUT/timings_hertz_fastsim.json" 2>/dev/null
  cp "$d/ne/timings.json" "$OUT/timings_numerical_exact.json" 2>/dev/null
}
{ nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv; echo "commit ${COMMIT:-unknown}"; } \
  >> "$OUT/summary.log" 2>&1
groups=${*:-solver stages}
for g in $groups; do $g; done
