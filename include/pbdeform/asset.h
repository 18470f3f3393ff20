// A prop made once and placed many times (a crate in every corner of a level): its body
// settings with the link colouring done, and its render mesh's skin binding. Placing an
// instance costs the World's share of it, not the voxelising, colouring and binding again.
#pragma once

#include <optional>

#include "pbdeform/executor.h"
#include "pbdeform/mesh.h"
#include "pbdeform/settings.h"
#include "pbdeform/skin.h"

namespace pbdeform {

struct BodyAsset {
    BodySettings body{};       // cage.link_colours filled
    std::optional<Skin> skin;  // bound to body's rest shape; copy it for each instance
};

// Colours the body's links (unless given) and binds render_mesh to its rest particles (when
// not null). Each instance: World::add_instances(asset.body, poses) and a copy of asset.skin
// per instance, started with skin.reset_rotations(pose.rotation) and updated with that
// instance's body. The binding lives in the asset's rest
// frame, and a posed instance's particle frames carry the pose's rotation, so one binding
// skins every pose. Throws std::invalid_argument as World::add_body and Skin do.
BodyAsset make_body_asset(BodySettings body, const Mesh* render_mesh = nullptr, const SkinSettings& skin = {},
                          TaskExecutor* exec = nullptr);

}  // namespace pbdeform
