// tools/reference/tfjs_local_model.js — a TensorFlow.js IOHandler reading a graph model's
// model.json and its weight shards from the local file system (tfjs's own http loader needs a
// server). Used by the TFJS peers: tools/reference/run_tfjs.js, tools/people_eval/movenet_tfjs.js.
'use strict';
const fs = require('fs');
const path = require('path');

function localModel(jsonPath) {
  return {
    load: async () => {
      const model = JSON.parse(fs.readFileSync(jsonPath, 'utf8'));
      const dir = path.dirname(jsonPath);
      const weightSpecs = [];
      const parts = [];
      for (const group of model.weightsManifest) {
        for (const spec of group.weights) weightSpecs.push(spec);
        for (const file of group.paths) parts.push(fs.readFileSync(path.join(dir, file)));
      }
      const all = Buffer.concat(parts);
      return {
        modelTopology: model.modelTopology,
        format: model.format,
        generatedBy: model.generatedBy,
        convertedBy: model.convertedBy,
        signature: model.signature,
        userDefinedMetadata: model.userDefinedMetadata,
        weightSpecs,
        weightData: all.buffer.slice(all.byteOffset, all.byteOffset + all.byteLength),
      };
    },
  };
}

module.exports = { localModel };
