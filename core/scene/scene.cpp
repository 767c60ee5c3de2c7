// scene.cpp: helpers of the in-memory scene description.
#include "core/scene/scene.h"

namespace dmap {

std::optional<ShapeParams> analyticShape(const ObjectSource& s) {
    if (auto* p = std::get_if<Sphere>(&s)) return ShapeParams(*p);
    if (auto* p = std::get_if<Torus>(&s)) return ShapeParams(*p);
    if (auto* p = std::get_if<Box>(&s)) return ShapeParams(*p);
    if (auto* p = std::get_if<Tetrahedron>(&s)) return ShapeParams(*p);
    return std::nullopt;
}

} // namespace dmap
