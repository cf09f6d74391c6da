// The agents plugin library: sac, flow_estimator, estimated_flow_controller, open_loop.
#include "rheo_agents/estimated_flow_controller.hpp"
#include "rheo_agents/flow_estimator.hpp"
#include "rheo_agents/open_loop.hpp"
#include "rheo_agents/sac.hpp"

#include <rheo/plugin.hpp>

namespace rheo::agents {

void register_plugins(Registry& r) {
  r.add<Agent>("sac", "Soft Actor-Critic: squashed-Gaussian actor, twin critics, automatic temperature (libtorch)",
               sac_schema(), [](const Config& c, const Context& x) { return std::make_unique<Sac>(sac_params(c), x); });
  r.add<Agent>("flow_estimator", "flow characteristic estimator: MLP from state-action history to mu, trained on a sac replay buffer",
               flow_estimator_schema(),
               [](const Config& c, const Context& x) { return std::make_unique<FlowEstimator>(flow_estimator_params(c), c, x); });
  r.add<Agent>("estimated_flow_controller", "a trained sac controller fed the flow estimator's online estimate (pi_o(mu_hat))",
               estimated_flow_controller_schema(), [](const Config& c, const Context&) {
                 return std::make_unique<EstimatedFlowController>(estimated_flow_controller_params(c), c);
               });
  r.add<Agent>("open_loop", "scripted travelling-wave torques (sinusoid per control step, phase lag between joints)",
               open_loop_schema(), [](const Config& c, const Context&) { return std::make_unique<OpenLoop>(open_loop_params(c)); });
}

}  // namespace rheo::agents

RHEO_PLUGIN_LIBRARY(rheo::agents::register_plugins)
