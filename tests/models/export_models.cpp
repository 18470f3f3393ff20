// Writes every procedural model as DIR/NAME.obj, for looking at them in a viewer.
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>

#include "models.h"

int main(int argc, char** argv) {
    if (argc != 2) {
        std::fprintf(stderr, "usage: %s DIR\n", argv[0]);
        return 2;
    }
    try {
        const std::filesystem::path dir = argv[1];
        std::filesystem::create_directories(dir);
        for (const std::string& name : pbdeform::models::model_names()) {
            const pbdeform::Mesh mesh = pbdeform::models::make_model(name);
            const std::filesystem::path path = dir / (name + ".obj");
            std::ofstream out(path);
            pbdeform::write_obj(out, mesh, name);
            out.close();
            if (!out) {
                std::fprintf(stderr, "%s: cannot write\n", path.string().c_str());
                return 1;
            }
            std::printf("%s: %zu triangles\n", path.string().c_str(), mesh.indices.size() / 3);
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "%s\n", e.what());
        return 1;
    }
    return 0;
}
