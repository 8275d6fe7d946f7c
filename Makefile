# Two commands do everything on a fresh machine: `make demo` and `make test`.
PY := .venv/bin/python
APT_PKGS := gcc-avr avr-libc binutils-avr simavr libsimavr-dev libelf-dev pkg-config chromium chromium-driver

.PHONY: demo test lint venv toolchain firmware bench clean

# uv (from PyPI, into the venv) installs what pip would, the same versions, with less CPU:
# parallel downloads and the bytecode compiled on every core (docs/benchmarks.md, suite).
.venv/.installed: pyproject.toml
	python3 -m venv .venv
	$(PY) -m pip install -q uv
	$(PY) -m uv pip install -q --python $(PY) --compile-bytecode -e '.[dev]'
	touch $@

venv: .venv/.installed

# The firmware tests need avr-gcc and libsimavr, the browser test of `swarm view`
# Debian's chromium and chromedriver. Install them where we can (root with apt);
# otherwise stop and say what is missing rather than skip tests.
toolchain:
	@if command -v avr-gcc >/dev/null && pkg-config --exists simavr 2>/dev/null && [ -f /usr/include/simavr/sim_avr.h ] \
			&& [ -x /usr/bin/chromium ] && [ -x /usr/bin/chromedriver ]; then \
		exit 0; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
		echo "installing $(APT_PKGS)"; \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $(APT_PKGS) >/dev/null; \
	else \
		echo "error: the firmware and browser tests need: $(APT_PKGS)"; \
		echo "       run: sudo apt-get install -y $(APT_PKGS)"; exit 1; \
	fi

firmware: toolchain
	$(MAKE) -C firmware

demo: venv
	.venv/bin/swarm demo

# Two pytest workers (pytest-xdist), one per core: every multi-process test has its own
# ports and children. JOBS=0 runs the suite in one process.
# PYTHONDONTWRITEBYTECODE (set on some machines, this one among them) would make each of the
# processes the suite starts compile the project's modules anew: ~0.1 CPU s an agent start.
JOBS ?= 2
# mypy (~30 CPU s cold, one core) runs beside pytest, whose two workers leave part of a core idle
# as their runs wait on each other; its report follows pytest's, and either failing fails the target.
test: venv toolchain
	$(PY) -m ruff check .
	@$(PY) -m mypy > .venv/mypy.log 2>&1 & mypy=$$!; \
	PYTHONDONTWRITEBYTECODE= $(PY) -m pytest $(if $(filter 0,$(JOBS)),,-n $(JOBS) --dist worksteal); tests=$$?; \
	wait $$mypy; types=$$?; echo "mypy (beside the tests):"; cat .venv/mypy.log; [ $$tests = 0 ] && [ $$types = 0 ]

# Benchmarks are run by hand on an idle machine (docs/benchmarks.md says which
# command gives each table); this lists them rather than running all for an hour.
bench: venv
	@for f in bench/*.py; do sed -n 3p $$f | sed 's/^ *//'; done

clean:
	rm -rf .venv demo-out
	-$(MAKE) -C firmware clean
