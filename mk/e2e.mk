# mk/e2e.mk — the end-to-end benchmark rendered by Blender (tools/e2e, docs/e2e.md).
#   $(BUILD)/e2e     tools/e2e (libmtc.a + the BVH reader of weights_tool/); not part of mtc
#   make eval-e2e    the fixed subset (8 clips, 64 frames): scenes, Blender renders (cached by checksum
#                    under ~/.cache/mtc/e2e), MediaPipe Holistic on the frames, the four systems scored;
#                    FULL=1 adds the 1,600-frame full set; TUNE=1 6 more tuning clips (48 frames);
#                    E2E_HOLISTIC=0 skips the Holistic peer.
E2E := $(BUILD)/e2e
E2E_OBJ := $(BUILD)/obj/tools/e2e/e2e.o $(BUILD)/obj/tools/e2e/score.o $(BUILD)/obj/weights_tool/body_assets.o

$(BUILD)/obj/tools/e2e/%.o: tools/e2e/%.cpp
	@mkdir -p $(dir $@)
	$(CXX) $(CPPFLAGS) -Iweights_tool -Itools/track_eval $(CXXFLAGS) -c $< -o $@
$(E2E): $(E2E_OBJ) $(LIB)
	$(CXX) $(E2E_OBJ) $(LIB) $(LDFLAGS) -o $@
-include $(BUILD)/obj/tools/e2e/e2e.d $(BUILD)/obj/tools/e2e/score.d

.PHONY: eval-e2e
eval-e2e: $(E2E) $(CAPTURE_MODELS)
	FULL=$(FULL) TUNE=$(TUNE) bash tools/e2e/run.sh $(E2E) $(BUILD)/e2e_out
