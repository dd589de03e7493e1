# The two commands of the README: `make reproduce` (the main job) and `make test` (the test suite).
# Both install what they need first (Debian packages, then the .venv); running them twice is safe.

PYTHON ?= python3
VENV   := .venv
STAMP  := $(VENV)/.installed
APT_PACKAGES := gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm clang cppcheck valgrind
APT_TOOLS    := arm-none-eabi-gcc qemu-system-arm clang cppcheck valgrind

.PHONY: setup system reproduce test bench clean

setup: system $(STAMP)

# Debian packages for the cross compiler, the emulator, the fuzzer and the static checks.
system:
	@missing=""; for t in $(APT_TOOLS); do command -v $$t >/dev/null 2>&1 || missing="$$missing $$t"; \
	  done; test -f /usr/lib/arm-none-eabi/newlib/libc.a || missing="$$missing newlib"; \
	  if [ -n "$$missing" ]; then echo "installing Debian packages (missing:$$missing)"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $(APT_PACKAGES) >/dev/null; \
	  fi

# The Python environment, pinned in pyproject.toml (torch==2.13.0 is the CPU build on disk).
$(STAMP): pyproject.toml
	@test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -q --disable-pip-version-check -e '.[test]'
	@touch $@

reproduce: setup
	$(VENV)/bin/tiltctl reproduce

test: setup
	$(VENV)/bin/python -m pytest -q

bench: setup
	$(VENV)/bin/tiltctl bench

clean:
	rm -rf build
