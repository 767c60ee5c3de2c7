// Converts a sphere to a .vdb and renders it with the installed dmap library.
#include "core/levelset/nano.h"
#include "core/levelset/narrowband.h"
#include "render/renderer.h"
#include "vdbio/vdb_file.h"

int main(int argc, char** argv) {
    if (argc != 2) return 2;
    const dmap::AnalyticSdf sphere(dmap::Sphere{dmap::Vec3d(0.0), 10.0});
    auto grid = dmap::sampleNarrowBand(sphere, 0.5, 3.0, true);
    grid->setName("ball");
    dmap::initVdb();
    dmap::writeVdb(argv[1], {grid});
    std::vector<dmap::RenderObject> objects;
    objects.push_back(dmap::prepareObject(dmap::toNano(*grid, dmap::Encoding::Float, dmap::NanoUse::Render), dmap::SceneObject{}));
    dmap::CameraSpec camera;
    camera.eye = dmap::Vec3d(0, 0, 40);
    camera.lookAt = dmap::Vec3d(0.0);
    const auto image = dmap::render(objects, dmap::makeCamera(camera, 64, 64, dmap::BBoxd()), dmap::RenderSettings{}).image;
    return image.rgba[4 * (32 * 64 + 32) + 3] == 1.0f && image.rgba[3] == 0.0f ? 0 : 1; // centre hit, corner miss
}
