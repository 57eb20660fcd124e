# Shading Lab: the two commands of the README are `make demo` and `make test`.
.PHONY: setup demo test test-4.5 test-5.3 build bench clean

PY53 := .venv/blender-5.3/bin/python
DEMO_USER := out/blender-user

setup:
	tools/setup.sh

build: setup
	mkdir -p dist
	$(PY53) $$( $(PY53) -c 'import bpy,os;print(os.path.join(bpy.utils.system_resource("SCRIPTS"),"addons_core","bl_pkg","cli","blender_ext.py"))' ) build --source-dir . --output-dir dist

demo: setup
	rm -rf $(DEMO_USER)
	BLENDER_USER_RESOURCES=$(CURDIR)/$(DEMO_USER) $(PY53) tools/install_extension.py dist
	BLENDER_USER_RESOURCES=$(CURDIR)/$(DEMO_USER) blender_tests/blender -b --python-exit-code 1 --python examples/demo.py -- out

test:
	tools/test.sh

test-4.5:
	tools/test.sh 4.5

test-5.3:
	tools/test.sh 5.3

bench: setup
	BLENDER_PYTHON=$(CURDIR)/$(PY53) $(PY53) benchmarks/bench_vertex_colors.py

clean:
	rm -rf out dist

# The failure-mode gallery: docs/images/gallery/*.png and docs/failure-modes.md.
.PHONY: gallery
gallery:
	$(PY53) docs/make_gallery.py

# The full speed-against-accuracy sweep: regenerates docs/bench.md and docs/images/bench/.
.PHONY: bench-sweep
bench-sweep: setup
	rm -rf out/bench-user
	mkdir -p docs/images/bench
	BLENDER_USER_RESOURCES=$(CURDIR)/out/bench-user $(PY53) tools/install_extension.py dist
	BLENDER_USER_RESOURCES=$(CURDIR)/out/bench-user blender_tests/blender --command shading_lab bench --output docs/images/bench --markdown docs/bench.md

# The picture of the result in docs/first-five-minutes.md (installs the extension into a temporary user folder).
.PHONY: pictures
pictures: setup
	blender_tests/blender -b --python-exit-code 1 --python docs/make_pictures.py

# The real window's pictures in README.md and docs/first-five-minutes.md: the real Blender 5.2
# under Xvfb (the Debian root of tools/debian_root.sh; needs root and the network the first time).
.PHONY: real-pictures
real-pictures: setup
	tools/debian_root.sh
	$(PY53) real_blender_tests/make_window_pictures.py

# docs/ray-tracing.md: forward tracing's cost against backward tracing, with the product's ray engine.
.PHONY: ray-tracing
ray-tracing:
	$(PY53) docs/make_ray_tracing.py
