// scene_file.h: the scene file (JSON, docs/scene-format.md), parsed strictly into
// the scene description of core/scene/scene.h.
//
// A scene lists only what it needs; every other field has the default below.
// Unknown keys, wrong types and out-of-range values throw UserError naming the
// file, the key's JSON pointer and line, the problem and the valid range. Paths
// inside the scene are resolved relative to the scene file.
#pragma once

#include "core/scene/scene.h"

#include <filesystem>
#include <string>

namespace dmap {

Scene parseSceneFile(const std::filesystem::path& file);
/// `baseDir` resolves relative paths; `displayName` names the input in messages.
Scene parseSceneText(const std::string& text, const std::filesystem::path& baseDir,
                     const std::string& displayName);

/// An analytic shape as the JSON of a scene source ({"sphere": {...}}), the text
/// dmap stores in a grid's "dmap:reference" metadata; printed doubles read back exactly.
std::string shapeJson(const ShapeParams& shape);
/// The inverse of shapeJson; UserError naming displayName for anything else.
ShapeParams parseShapeJson(const std::string& text, const std::string& displayName);

} // namespace dmap
