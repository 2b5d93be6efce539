#include "sim/farm/farm_world.h"

#include <array>
#include <cmath>

#include "clients/udp_socket.h"
#include "proto/robot.h"
#include "sim/world/world.h"

namespace morphd::farm {

proto::RobotDescription LoadFarmRobot(const std::string& name) { return sim::LoadRobot(name); }
std::vector<std::string> FarmRobotNames() { return sim::RobotNames(); }

struct FarmWorld::Impl {
  std::unique_ptr<sim::World> world;
  mutable std::mutex mu;                // guards everything below but `world`
  sim::SensorReading reading;           // latest step's
  clients::RobotState state;            // the same, as the daemon reads it
  clients::JointCommand command;
  bool commanded = false;
  clients::LinkCounters counters;
  // The PD the world holds (rad absolute, N m/rad, N m s/rad); owned by the Step thread.
  JointArray target{}, kp{}, kd{};
  bool dirty = true;
  // FillTick state
  std::array<Eigen::Vector3d, 4> last_foot;
  bool have_last = false, was_fallen = false;

  void Publish(const sim::SensorReading& r) {
    clients::RobotState s;
    const Eigen::Quaterniond& q = r.base_quat;
    s.quaternion = {float(q.w()), float(q.x()), float(q.y()), float(q.z())};
    for (int i = 0; i < 3; ++i) {
      s.gyro[i] = float(r.base_ang_vel_body[i]);
      s.rpy[i] = float(r.rpy[i]);
    }
    s.q = r.q;
    s.dq = r.qd;
    s.tau = r.tau;
    for (int leg = 0; leg < kNumLegs; ++leg) s.foot_force[leg] = float(r.foot_force_world[leg].norm());
    std::lock_guard<std::mutex> lock(mu);
    s.packets = ++counters.received;
    state = s;
    reading = r;
  }
  // Non-finite or negative values are refused per joint (that joint keeps its last target and
  // gains); damping = zero stiffness with the command's kd.
  void Apply(const clients::JointCommand& c) {
    for (int j = 0; j < kNumJoints; ++j) {
      const double p = c.damping ? 0.0 : c.kp[j];
      if (!std::isfinite(c.q[j]) || std::abs(c.q[j]) > 1e3 || !std::isfinite(p) || p < 0 ||
          !std::isfinite(c.kd[j]) || c.kd[j] < 0)
        continue;
      target[j] = c.q[j];
      if (kp[j] != p || kd[j] != c.kd[j]) dirty = true;
      kp[j] = p;
      kd[j] = c.kd[j];
    }
  }
};

FarmWorld::FarmWorld(const proto::RobotDescription& robot, double slope_deg, bool randomize,
                     uint64_t seed, double step_s, std::string name)
    : impl_(std::make_unique<Impl>()), name_(std::move(name)) {
  sim::EpisodeConfig ep;
  ep.robot = robot;
  ep.slope_deg = slope_deg;
  ep.seed = seed;
  ep.randomize = randomize;
  ep.options.control_dt = step_s;
  impl_->world = std::make_unique<sim::World>(ep);
  // Until the daemon commands anything the robot holds its default posture (its own
  // controller stood it up), as the sim bridge does.
  impl_->target = impl_->world->default_joint_angles();
  impl_->kp = JointKp(robot);
  impl_->kd = JointKd(robot);
  impl_->Publish(impl_->world->reading());
}

FarmWorld::~FarmWorld() = default;

bool FarmWorld::ReadState(clients::RobotState* out) {
  std::lock_guard<std::mutex> lock(impl_->mu);
  *out = impl_->state;
  out->receive_time_s = clients::MonotonicSeconds();
  return true;
}

void FarmWorld::WriteCommand(const clients::JointCommand& cmd) {
  std::lock_guard<std::mutex> lock(impl_->mu);
  impl_->command = cmd;
  impl_->commanded = true;
  ++impl_->counters.sent;
}

clients::LinkCounters FarmWorld::counters() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->counters;
}

void FarmWorld::Step() {
  Impl& m = *impl_;
  {
    std::lock_guard<std::mutex> lock(m.mu);
    if (m.commanded) m.Apply(m.command);
  }
  if (m.dirty) {
    m.world->SetPdGains(m.kp, m.kd);
    m.dirty = false;
  }
  m.Publish(m.world->StepAbsolute(m.target));
}

double FarmWorld::sim_time() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->reading.time;
}

bool FarmWorld::FillTick(eval::TickRecord* t, double dt, std::string* fall_reason) {
  Impl& m = *impl_;
  std::lock_guard<std::mutex> lock(m.mu);
  const sim::SensorReading& r = m.reading;
  t->time = r.time;
  t->lin_vel_body = r.base_lin_vel_body;
  t->ang_vel_body = r.base_ang_vel_body;
  t->rpy = r.rpy;
  t->base_pos = r.base_pos_world;
  t->base_height = r.base_height;
  t->contact = r.foot_contact;
  for (int leg = 0; leg < kNumLegs; ++leg)
    t->foot_slip[leg] = (m.have_last && r.foot_contact[leg])
                            ? (r.foot_pos_world[leg] - m.last_foot[leg]).norm() / dt
                            : 0.0;
  m.last_foot = r.foot_pos_world;
  m.have_last = true;
  t->fallen = r.fallen;
  const bool new_fall = r.fallen && !m.was_fallen;
  if (new_fall) *fall_reason = r.fall_reason;
  m.was_fallen = r.fallen;
  return new_fall;
}

}  // namespace morphd::farm
