# The two commands of the README, and the pieces CI runs. Every target runs the idempotent
# set-up first, so a fresh Debian 12 machine needs nothing else.
SHELL := /bin/bash
CARGO ?= cargo
SAMPLE := assets/speech/arctic_a0007.wav
# PyO3 finds the same Python for the workspace's builds as for the wheel's, so `make python`
# does not rebuild it.
export PYO3_PYTHON := $(CURDIR)/.venv/bin/python

.PHONY: run test setup lint robot-build firmware unit-build unit stress python fuzz reference-check bench

## The main job: the bundled speech moves the simulated head (features → network → shaper →
## Dynamixel bus on a pty → MuJoCo), in real time, and a video of it with the speech. The build
## machines have no sound card, hence --no-audio; drop it to hear the speech while it moves.
run: setup
	$(CARGO) run --release --quiet --features sim -- speak $(SAMPLE) --no-audio --render target/nod-speak.mp4

## Every test: formatting, lints, no_std build, the robot build, unit, property and integration
## tests. The workspace builds with the simulated head (cargo feature `sim`). The fuzz targets
## are built while the stress and Python tests run, then fuzzed. Not beside the unit tests: the
## hardware twins share one `nod sim` whose limp head sags while a loaded machine is slow to
## start the next test, and a head that starts outside its limits is a different test.
test: setup lint robot-build firmware unit
	@scripts/fuzz --build >target/fuzz-build.log 2>&1 & build=$$!; status=0; \
	$(MAKE) --no-print-directory stress python || status=$$?; \
	wait $$build || { echo "the fuzz build failed:"; cat target/fuzz-build.log; exit 1; }; \
	exit $$status
	$(MAKE) --no-print-directory fuzz

setup:
	@scripts/setup

lint:
	$(CARGO) fmt --all --check
	$(CARGO) clippy --workspace --all-targets --release --features nod/sim -- -D warnings
	$(CARGO) clippy -p nod --release -- -D warnings
	# The shared core and the bridge's logic must build for the microcontroller: proof that
	# they are no_std.
	$(CARGO) build -p nod-core -p nod-bridge --release --target thumbv7em-none-eabihf

## The binary a robot gets from `cargo install --path host` (its features; built unoptimised
## here): no simulator, no path into the checkout, runs from anywhere.
robot-build:
	scripts/check_robot_build

## The bridge firmware, each board its own build out of the host workspace (run from its
## folder: its .cargo/config.toml picks the Cortex-M target by where cargo runs). MPS2-AN386
## (QEMU's Cortex-M4F): built, its on-target tests run in QEMU (`cargo test`, semihosting),
## and tests/bridge_*.rs run the release ELF. Raspberry Pi Pico (RP2040): built and sized.
FIRMWARE := firmware/boards/mps2-an386
PICO := firmware/boards/rp-pico
firmware:
	cd $(FIRMWARE) && $(CARGO) fmt --check
	cd $(FIRMWARE) && $(CARGO) clippy --release --all-targets -- -D warnings
	cd $(FIRMWARE) && $(CARGO) build --release
	cd $(FIRMWARE) && $(CARGO) test --release
	cd $(PICO) && $(CARGO) fmt --check
	cd $(PICO) && $(CARGO) clippy --release -- -D warnings
	cd $(PICO) && $(CARGO) build --release
	size target/thumbv7em-none-eabihf/release/nod-bridge-mps2-an386 \
		target/thumbv6m-none-eabi/release/nod-bridge-rp-pico

## The examples (the searches and bench_bridge) are compiled by lint's clippy, not linked here.
## The test files `stress` runs beside a load are run there, not twice.
STRESSED := bridge_chain speak
TEST_FILES := $(filter-out $(STRESSED),$(basename $(notdir $(wildcard tests/*.rs sim/tests/*.rs))))
## Every test executable, built once (the unit tests run them).
unit-build:
	$(CARGO) test --workspace --release --features nod/sim --no-run --quiet
	$(CARGO) test --manifest-path vendor/dynamixel2/Cargo.toml --release --lib --target-dir target --no-run --quiet
## The test files on two lanes (scripts/unit_tests); then tests/speak.rs's hardware twins
## through `nod sim`'s pty as through a robot's port, and the patched dynamixel2's own tests,
## nod's stuffing cases among them (NOD-PATCH.md).
unit: unit-build
	scripts/unit_tests $(addprefix --test ,$(TEST_FILES))
	scripts/hardware_twins_on_sim
	$(CARGO) test --manifest-path vendor/dynamixel2/Cargo.toml --release --lib --target-dir target

## The bridge and speak tests, beside `stress-ng --cpu 4` (a busy robot computer): they must
## hold there (`scripts/stress_tests 20 …` for the 20-run check).
stress:
	scripts/stress_tests 1 $(STRESSED)

## nod for Python (python/): its wheel built with maturin in the workspace's target/ (so it
## reuses what `unit` compiled), installed into .venv, and pytest against it, the `nod` binary the
## unit tests built and the simulated head. `auditwheel skip`: the wheel is for this machine
## (build.rs records MuJoCo's folder as its run-time path), not for PyPI.
WHEEL := target/python-wheel
python: setup
	rm -rf $(WHEEL)
	.venv/bin/maturin build --quiet --release --interpreter .venv/bin/python --auditwheel skip \
		--manifest-path python/Cargo.toml --target-dir target --out $(WHEEL)
	.venv/bin/pip install -q --disable-pip-version-check --no-deps --force-reinstall $(WHEEL)/*.whl
	NOD_BIN=$(CURDIR)/target/release/nod .venv/bin/python -m pytest -q python/tests

## Coverage-guided fuzzing of every parser and decoder, 7 s per target (56 s in all).
fuzz:
	scripts/fuzz 7

## Agreement with librosa and Praat on every real recording at hand (../shared/corpus by path).
reference-check: setup
	$(CARGO) build --release --quiet --features sim
	.venv/bin/python tests/fixtures/reference/make_reference.py --compare target/release/nod \
		$(SAMPLE) $(wildcard ../shared/corpus/clips/*.wav)

## Benchmarks recorded in BENCHMARKS.md.
bench: setup
	taskset -c 0 $(CARGO) bench --bench features --bench model
	$(CARGO) bench -p nod-sim --bench sim
	$(CARGO) bench -p nod --features sim --bench control_loop --bench listen
	scripts/bench_speak_sync
	scripts/bench_features_vs_python
	scripts/bench_training_vs_sklearn
	scripts/bench_hmm_vs_hmmlearn
	scripts/bench_load
