# clothsim: the Makefile is the pipeline. Logs -> .rrd / PNG / video are file targets with real dependencies:
# editing a scene re-simulates only that scene; re-rendering never re-simulates.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
CLOTHSIM := $(VENV)/bin/clothsim
STAMP := $(VENV)/.installed

SCENE ?= pinned2
SHADER ?= phong
FRAMES ?=
SIZE ?= 800x600
OUT ?= out
SCENES := pinned2 pinned4 sphere plane selfCollision table flag rollingSphere tablecloth
DEMO_SECONDS ?= 3

FRAMES_ARG := $(if $(FRAMES),--frames $(FRAMES),--duration $(DEMO_SECONDS))

.PHONY: all demo test test-fast bench chart golden golden-images proto foxglove-proto venv egl clean help simulate replay render sheet
all: demo
# logs and recordings are products, not intermediates: never delete them after a chained build
.SECONDARY:
.SECONDEXPANSION:

help:
	@echo "make demo            set up .venv, simulate, replay and render every reference scene into $(OUT)/"
	@echo "make test            set up .venv and run the test suite"
	@echo "make simulate SCENE=sphere       $(OUT)/logs/SCENE.mcap"
	@echo "make replay SCENE=sphere         $(OUT)/logs/SCENE.rrd"
	@echo "make render SCENE=sphere SHADER=mirror [SIZE=800x600] [RENDER_FRAMES=0:90:3]   PNGs + MP4 from the log"
	@echo "make sheet SCENE=sphere        every shader side by side, last frame"
	@echo "make bench [scale]  benchmarks; scale: 32²..512², self-collision on/off, vs one thread and vs 950c23e"
	@echo "make chart / make golden / make proto"

# --- set-up ---------------------------------------------------------------------------------------------
venv: $(STAMP)
$(STAMP): pyproject.toml
	@$(MAKE) --no-print-directory egl
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test,usd]'
	touch $@

# Headless rendering needs Mesa's EGL; install it when missing and we are root (Debian/Ubuntu).
egl:
	@if ! ldconfig -p 2>/dev/null | grep -q 'libEGL_mesa'; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "installing Mesa EGL (libegl1 libegl-mesa0 libgl1-mesa-dri)"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libegl1 libegl-mesa0 libgl1-mesa-dri >/dev/null; \
	  else echo "warning: Mesa EGL not found; rendering needs: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri"; fi; \
	fi

# --- tests and measurements -----------------------------------------------------------------------------
test: $(STAMP)
	$(PY) -m pytest -q -n 2 --dist loadgroup

test-fast: $(STAMP)
	$(PY) -m pytest -q -x -m "not slow"

# `make bench` runs every default area; `make bench scale` (or any areas named after bench) runs just those
BENCH_AREAS := $(if $(filter bench,$(MAKECMDGOALS)),$(filter-out bench,$(MAKECMDGOALS)))
bench: $(STAMP)
	$(PY) -m bench $(BENCH_AREAS)
ifneq ($(BENCH_AREAS),)
.PHONY: $(BENCH_AREAS)
$(BENCH_AREAS):
	@:
endif

golden: $(STAMP)
	$(PY) -m tests.make_golden

proto:
	$(PY) -m grpc_tools.protoc -Ischemas --include_imports --descriptor_set_out=schemas/cloth.desc schemas/cloth.proto

foxglove-proto: $(STAMP)
	$(PY) -m tests.make_foxglove_desc

# --- the pipeline ---------------------------------------------------------------------------------------
$(OUT)/logs/%.mcap: scenes/%.json $$(wildcard scenes/models/*.obj) $(STAMP)
	$(CLOTHSIM) simulate scenes/$*.json $(FRAMES_ARG) --out $@ --force

# beside its log, where `clothsim replay LOG.mcap` writes it too
$(OUT)/logs/%.rrd: $(OUT)/logs/%.mcap
	$(CLOTHSIM) replay $< --save $@

# A scene's fitting shader for the demo.
SHADER_pinned2 := phong
SHADER_pinned4 := normal
SHADER_sphere := mirror
SHADER_plane := texture
SHADER_selfCollision := phong
SHADER_table := texture
SHADER_flag := phong
SHADER_rollingSphere := phong
SHADER_tablecloth := texture
# and a camera that shows it: cloths that end up lying down are seen from 40 degrees above
CAMERA_plane := --camera-phi 50
CAMERA_selfCollision := --camera-phi 50
CAMERA_sphere := --camera-phi 70
CAMERA_table := --camera-phi 60
CAMERA_flag := --camera-theta 60 --camera-phi 70
CAMERA_rollingSphere := --camera-phi 75
CAMERA_tablecloth := --camera-phi 60 --camera-theta 60
CAMERA ?=
RENDER_FRAMES ?=
VIDEO_FRAMES := ::3

$(OUT)/renders/%.mp4: $(OUT)/logs/$$(firstword $$(subst /, ,$$*)).mcap
	$(CLOTHSIM) render $< --shader $(notdir $*) --size $(SIZE) --fit $(or $(CAMERA),$(CAMERA_$(firstword $(subst /, ,$*)))) \
	  --frames $(if $(RENDER_FRAMES),$(RENDER_FRAMES),$(VIDEO_FRAMES)) \
	  --out $(OUT)/renders/$* --video $@ --quiet

$(OUT)/sheets/%.png: $(OUT)/logs/%.mcap
	$(CLOTHSIM) render $< --shader all --frames=-1: --size 480x360 --fit $(or $(CAMERA),$(CAMERA_$*)) --sheet --no-png \
	  --out $(OUT)/sheets/$* --quiet
	mv $(OUT)/sheets/$*/sheet.png $@ && rmdir $(OUT)/sheets/$* 2>/dev/null || true

simulate: $(OUT)/logs/$(SCENE).mcap
replay: $(OUT)/logs/$(SCENE).rrd
render: $(OUT)/renders/$(SCENE)/$(SHADER).mp4
sheet: $(OUT)/sheets/$(SCENE).png

DEMO_TARGETS := $(foreach s,$(SCENES),$(OUT)/logs/$(s).rrd $(OUT)/renders/$(s)/$(SHADER_$(s)).mp4 $(OUT)/sheets/$(s).png)
demo: $(STAMP)
	$(MAKE) --no-print-directory $(DEMO_TARGETS)
	@echo
	@echo "logs (MCAP):     $(OUT)/logs/*.mcap        (clothsim info $(OUT)/logs/sphere.mcap)"
	@echo "rerun:           $(OUT)/logs/*.rrd         (.venv/bin/rerun $(OUT)/logs/sphere.rrd)"
	@echo "videos + PNGs:   $(OUT)/renders/SCENE/SHADER.mp4 and $(OUT)/renders/SCENE/SHADER/frame_*.png"
	@echo "shader sheets:   $(OUT)/sheets/*.png"

golden-images: $(STAMP)
	$(PY) -m tests.make_golden_images

chart: $(STAMP)
	$(CLOTHSIM) study --out $(OUT)/study
	cp $(OUT)/study/error_vs_cost.png $(OUT)/study/stability_map.png docs/images/

clean:
	rm -rf $(OUT) bench/results.json
