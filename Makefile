# Thin wrapper over scripts/bootstrap, CMake and CTest. See README.md.
BUILD_DIR ?= build
JOBS ?= $(shell nproc)

.PHONY: all bootstrap build test demo lint format docs clean deb install-test sanitize soak

all: build

bootstrap:
	@scripts/bootstrap

build: bootstrap
	@cmake --build $(BUILD_DIR) -j $(JOBS)

test: build
	@cd $(BUILD_DIR) && ctest --output-on-failure -j $(JOBS)
	@/usr/bin/python3 -m pytest -q model/tests

demo: build
	@scripts/demo

lint: build
	@scripts/lint

deb: bootstrap
	@scripts/deb

install-test: deb
	@scripts/install-test

format:
	@scripts/lint --fix

sanitize: bootstrap
	@scripts/sanitize

soak: build
	@scripts/soak

docs: build
	@$(BUILD_DIR)/bin/crane-draw --config deploy/config/crane.yaml --out docs/crane.svg
	@/usr/bin/python3 scripts/architecture.py --build $(BUILD_DIR) --out docs/architecture.svg

clean:
	@rm -rf $(BUILD_DIR) build-sanitize
