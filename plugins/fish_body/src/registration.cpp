#include "rheo_fish/bodies.hpp"

#include <rheo/registry.hpp>

namespace rheo::fish {

void register_fish_body_plugins(Registry& r) {
  r.add<Body>("fish_body", "articulated rigid multi-body fish (Featherstone ABA), skinned Poisson-disk surface markers",
              fish_body_schema(), [](const Config& c, const Context& x) { return std::make_unique<FishBody>(c, x); });
  r.add<Body>("rigid_shape", "rigid sphere, box or cylinder: fixed, prescribed motion or free", rigid_shape_schema(),
              [](const Config& c, const Context& x) { return std::make_unique<RigidShape>(c, x); });
}

}  // namespace rheo::fish
