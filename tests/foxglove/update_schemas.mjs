// Rewrites crates/presentation/src/report/foxglove/*.json from the pinned @foxglove/schemas
// (after `npm ci` here). `check.sh --schemas` fails when they differ from what is committed.
import { writeFileSync } from "node:fs";
import { createRequire } from "node:module";
// The package is CommonJS without an exports map: required by its file name.
const foxglove = createRequire(import.meta.url)("@foxglove/schemas/jsonschema.js");

const dir = new URL("../../crates/presentation/src/report/foxglove/", import.meta.url);
for (const name of ["FrameTransforms", "SceneUpdate", "PointCloud", "RawImage"]) {
  writeFileSync(new URL(`${name}.json`, dir), JSON.stringify(foxglove[name], null, 2) + "\n");
}
