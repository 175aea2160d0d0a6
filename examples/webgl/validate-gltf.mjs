// Khronos's glTF validator (npm gltf-validator, pinned in package.json) over refshade's
// scene.gltf files: one JSON line per file with its errors, warnings and first messages.
//   node examples/webgl/validate-gltf.mjs EXPORT/scene.gltf ...
import fs from "fs";
import path from "path";
import validator from "gltf-validator";

for (const file of process.argv.slice(2)) {
  const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(file)), {
    uri: file,
    externalResourceFunction: (uri) => new Promise((resolve, reject) => {
      try {
        resolve(new Uint8Array(fs.readFileSync(path.join(path.dirname(file), decodeURIComponent(uri)))));
      } catch (error) {
        reject(String(error));
      }
    }),
  });
  const { numErrors, numWarnings, messages } = report.issues;
  console.log(JSON.stringify({ file, errors: numErrors, warnings: numWarnings,
                               messages: messages.slice(0, 5).map((m) => `${m.code} ${m.pointer || ""}: ${m.message}`) }));
}
