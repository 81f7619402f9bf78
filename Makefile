# Mirrors CI locally. `make ci` is what .ci/run does; `make lint` adds fmt and clippy.
.PHONY: ci test fuzz soak run lint bench docs train-dynamics train-policies train-classifier
ci: test
	CARGO_PROFILE_RELEASE_DEBUG=line-tables-only bash scripts/fuzz.sh 15
test:
	bash scripts/test.sh
fuzz:
	bash scripts/fuzz.sh 600
soak:
	cargo build --release -q -p robocook-executive
	./target/release/robocook soak --runs 100 --seeds 2
run:
	bash scripts/run.sh
lint:
	cargo fmt --all --check
	cargo clippy --workspace --exclude robocook-pybridge --all-targets -- -D warnings
	cargo clippy -p robocook-pybridge -- -D warnings
train-dynamics:
	bash scripts/train_dynamics.sh
train-classifier:
	bash scripts/train_classifier.sh
train-policies:
	bash scripts/train_policies.sh
docs:
	cargo doc --workspace --exclude robocook-pybridge --no-deps
bench:
	bash bench/perception.sh
	bash bench/graph.sh
	bash bench/mpm.sh
	bash bench/dynamics.sh
