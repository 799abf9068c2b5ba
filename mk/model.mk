# mk/model.mk — the open total-body model: `make models` builds models/body.mtcmodel from the
# cached open assets (MakeHuman mesh, MediaPipe canonical face, CMU BVH) with weights_tool.
MODEL_ASSETS := bash tools/assets.sh
MODEL_FILES += models/body.mtcmodel

models/body.mtcmodel: $(WT)
	@mkdir -p models
	$(WT) build-body \
	  --mesh "$$($(MODEL_ASSETS) file human.zae)" \
	  --face "$$($(MODEL_ASSETS) file face_mesh_solution_packed_assets.data)" \
	  --face-js "$$($(MODEL_ASSETS) file face_mesh_solution_packed_assets_loader.js)" \
	  --bvh "$$($(MODEL_ASSETS) file 01_01.bvh)" \
	  -o $@

.PHONY: body-render
# Optional visual check in Blender (tools/render_body_blender.sh): posed OBJ -> PNG.
body-render: $(MTC) models/body.mtcmodel
	bash tools/render_body_blender.sh

.PHONY: body-poses
# Skinning/shape/expression check in Blender Workbench (tools/render_body_poses.sh): the poses in
# tools/body_poses/ -> build/body_renders/<pose>_{front,side,close,face,hand}.png.
body-poses: $(MTC) models/body.mtcmodel
	bash tools/render_body_poses.sh
