// The C++ run every binding test compares with: a scene stepped for some frames through the
// C++ API, then every body's particles and skinned vertices (float xyz, in body order) written
// raw to a file. Usage: pbdeform_reference SCENE FRAMES OUT
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <vector>

#include "pbdeform/executor.h"
#include "pbdeform/scene.h"
#include "pbdeform/skin.h"
#include "pbdeform/world.h"

using namespace pbdeform;

int main(int argc, char** argv) {
    if (argc != 4) {
        std::cerr << "usage: pbdeform_reference SCENE FRAMES OUT\n";
        return 2;
    }
    io::SceneResult r = io::load_scene(argv[1]);
    if (!r.ok()) {
        for (const auto& e : r.errors) std::cerr << e << '\n';
        return 1;
    }
    const io::Scene& scene = *r.scene;
    World world = io::make_world(scene);
    std::unique_ptr<TaskExecutor> exec;
    if (scene.solver.threads != 1) {
        exec = make_tbb_executor(scene.solver.threads);
        world.set_executor(exec.get());
    }
    std::vector<std::optional<Skin>> skins(world.body_count());
    for (std::size_t b = 0; b < skins.size() && b < scene.skins.size(); ++b)
        if (scene.skins[b]) skins[b].emplace(scene.skins[b]->mesh, world, world.body_at(b), scene.skins[b]->settings, exec.get());
    const long frames = std::atol(argv[2]);
    for (long f = 0; f < frames; ++f) world.step(scene.solver.dt);
    std::ofstream out(argv[3], std::ios::binary);
    for (std::size_t b = 0; b < world.body_count(); ++b) {
        const std::vector<Vec3> p = world.positions(world.body_at(b));
        out.write(reinterpret_cast<const char*>(p.data()), std::streamsize(p.size() * sizeof(Vec3)));
        if (!skins[b]) continue;
        skins[b]->update(world, world.body_at(b), exec.get());
        out.write(reinterpret_cast<const char*>(skins[b]->positions().data()), std::streamsize(skins[b]->vertex_count() * sizeof(Vec3)));
    }
    return out ? 0 : 1;
}
