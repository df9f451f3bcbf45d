// Benchmark harness: OMPL's C++ PRM with compiled validity checking, fed the same samples as
// cargo_prm. Built and run by tools/bench_compiled.py (never a runtime dependency):
//
//   g++ -O2 -std=c++17 tools/ompl_harness.cpp -I/usr/include/ompl-1.5 -I/usr/include/eigen3 \
//       -lompl -lfcl -lccd -o ompl_harness
//   ompl_harness indoor-exact|indoor-discrete|urban DIR
//
// DIR holds what the Python side wrote (little-endian raw arrays plus params.txt):
//   params.txt   one "key value..." per line: dim, n, low, high, radius, start, goal; indoor:
//                rows, cols, origin, resolution, step (discrete resolution as a fraction of the
//                space's extent); urban: nv, nf, r_quad, r_load, r_cable, cable_length
//   nodes.f64    (n, dim) milestones, metres (fed to PRM in order, as cargo_prm numbers them)
//   occ.u8, clearance.f64  (rows, cols) inflated grid (row 0 = bottom) and its clearance in
//                cells (indoor)
//   vertices.f64 (nv, 3), faces.i32 (nf, 3): the scene mesh in scene ENU metres (urban)
//
// Connection rule: each milestone is offered every earlier milestone within `radius` (OMPL's
// PRM with a radius connection strategy on its own nearest-neighbour structure), which is the
// set of pairs cargo_prm's radius rule tries. Query: start and goal are added as milestones by the
// same rule and PRM's constructSolution (A* over the roadmap) gives the path; the roadmap does not
// keep growing while it searches (OMPL's solve() would). Prints one JSON line.
//
// Motion checks:
//   indoor-exact     the exact cell traversal of indoor/grid_kernels.py (a segment touching an
//                    occupied cell, even at a corner, is rejected), same clearance shortcut
//   indoor-discrete  OMPL's DiscreteMotionValidator over a compiled grid look-up at `step`
//   urban            FCL on a BVH (OBBRSS) of the same mesh: the quadrotor sphere's capsule
//                    sweep, the load sphere's capsule sweep and the cable's thin prism (the same
//                    shapes and order as urban/collision.py's exact path, no Open3D pre-filter)

#include <ompl/base/MotionValidator.h>
#include <ompl/base/ProblemDefinition.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/PathGeometric.h>
#include <ompl/geometric/planners/prm/PRM.h>
#include <ompl/util/Console.h>

#include <fcl/fcl.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace ob = ompl::base;
namespace og = ompl::geometric;
using Clock = std::chrono::steady_clock;

static double seconds(Clock::time_point a, Clock::time_point b)
{
    return std::chrono::duration<double>(b - a).count();
}

template <typename T>
static std::vector<T> read_array(const std::string &path, size_t count)
{
    std::ifstream in(path, std::ios::binary);
    if (!in)
        throw std::runtime_error("cannot read " + path);
    std::vector<T> data(count);
    in.read(reinterpret_cast<char *>(data.data()), static_cast<std::streamsize>(count * sizeof(T)));
    if (static_cast<size_t>(in.gcount()) != count * sizeof(T))
        throw std::runtime_error(path + " is too short");
    return data;
}

static std::map<std::string, std::vector<double>> read_params(const std::string &path)
{
    std::ifstream in(path);
    if (!in)
        throw std::runtime_error("cannot read " + path);
    std::map<std::string, std::vector<double>> params;
    std::string line;
    while (std::getline(in, line))
    {
        std::istringstream words(line);
        std::string key;
        if (!(words >> key))
            continue;
        double v;
        while (words >> v)
            params[key].push_back(v);
    }
    return params;
}

// ------------------------------------------------------------------ indoor: the grid
struct Grid
{
    int rows, cols;
    double ox, oy, res;
    std::vector<uint8_t> occ;
    std::vector<double> clearance;

    bool cell_free(double x, double y) const
    {
        int ix = static_cast<int>(std::floor((x - ox) / res));
        int iy = static_cast<int>(std::floor((y - oy) / res));
        return ix >= 0 && iy >= 0 && ix < cols && iy < rows && !occ[iy * cols + ix];
    }

    // indoor/grid_kernels.py, one segment (cells = metres relative to the origin / res)
    bool segment_free(double x0, double y0, double x1, double y1) const
    {
        const double EPS = 1e-9;
        double u0 = (x0 - ox) / res, v0 = (y0 - oy) / res, u1 = (x1 - ox) / res,
               v1 = (y1 - oy) / res;
        double umin = std::min(u0, u1), umax = std::max(u0, u1);
        double vmin = std::min(v0, v1), vmax = std::max(v0, v1);
        if (!(umin >= -EPS && vmin >= -EPS && umax <= cols + EPS && vmax <= rows + EPS))
            return false;
        auto clamp = [](int v, int lo, int hi) { return std::min(std::max(v, lo), hi); };
        double ca = clearance[clamp(static_cast<int>(v0), 0, rows - 1) * cols +
                              clamp(static_cast<int>(u0), 0, cols - 1)];
        double cb = clearance[clamp(static_cast<int>(v1), 0, rows - 1) * cols +
                              clamp(static_cast<int>(u1), 0, cols - 1)];
        double du = u1 - u0, dv = v1 - v0;
        if (ca + cb > std::hypot(du, dv) + EPS)
            return true;
        int c_lo = std::max(static_cast<int>(std::ceil(umin - 1.0 - EPS)), 0);
        int c_hi = std::min(static_cast<int>(std::floor(umax + EPS)), cols - 1);
        for (int c = c_lo; c <= c_hi; ++c)
        {
            double va, vb;
            if (std::abs(du) < 1e-9)
            {
                va = vmin;
                vb = vmax;
            }
            else
            {
                double ua = std::max(c - EPS, umin), ub = std::min(c + 1.0 + EPS, umax);
                double ta = std::min(std::max((ua - u0) / du, 0.0), 1.0);
                double tb = std::min(std::max((ub - u0) / du, 0.0), 1.0);
                va = v0 + ta * dv;
                vb = v0 + tb * dv;
            }
            int r_lo = std::max(static_cast<int>(std::ceil(std::min(va, vb) - EPS - 1.0)), 0);
            int r_hi = std::min(static_cast<int>(std::floor(std::max(va, vb) + EPS)), rows - 1);
            for (int r = r_lo; r <= r_hi; ++r)
                if (occ[r * cols + c])
                    return false;
        }
        return true;
    }
};

// ------------------------------------------------------------------ urban: FCL on the scene
struct Scene
{
    std::shared_ptr<fcl::CollisionObjectd> scene;
    double r_quad, r_load, r_cable, cable;
    fcl::CollisionRequestd request;

    bool hits(const std::shared_ptr<fcl::CollisionGeometryd> &shape, const fcl::Matrix3d &rot,
              const fcl::Vector3d &pos) const
    {
        fcl::Transform3d tf = fcl::Transform3d::Identity();
        tf.linear() = rot;
        tf.translation() = pos;
        fcl::CollisionObjectd obj(shape, tf);
        fcl::CollisionResultd result;
        fcl::collide(&obj, scene.get(), request, result);
        return result.isCollision();
    }

    bool capsule_hits(const fcl::Vector3d &a, const fcl::Vector3d &b, double radius) const
    {
        fcl::Vector3d axis = b - a;
        double length = axis.norm();
        if (length <= 1e-9)
            return hits(std::make_shared<fcl::Sphered>(radius), fcl::Matrix3d::Identity(), a);
        fcl::Matrix3d rot =
            Eigen::Quaterniond::FromTwoVectors(fcl::Vector3d::UnitZ(), axis / length)
                .toRotationMatrix();
        return hits(std::make_shared<fcl::Capsuled>(radius, length), rot, (a + b) / 2);
    }

    bool sheet_hits(const fcl::Vector3d &a, const fcl::Vector3d &b) const
    {
        fcl::Vector3d normal = (b - a).cross(fcl::Vector3d::UnitZ());
        double norm = normal.norm();
        if (norm <= 1e-9)
            return false;  // a vertical move sweeps no sheet
        fcl::Vector3d n = normal / norm * r_cable;
        fcl::Vector3d down(0, 0, cable);
        fcl::Vector3d quad[4] = {a, b, b - down, a - down};
        auto verts = std::make_shared<std::vector<fcl::Vector3d>>();
        for (int s = -1; s <= 1; s += 2)
            for (const auto &q : quad)
                verts->push_back(q + s * n);
        static const std::vector<int> prism = {4, 0, 1, 2, 3, 4, 4, 7, 6, 5, 4, 0, 4, 5, 1,
                                               4, 1, 5, 6, 2, 4, 2, 6, 7, 3, 4, 3, 7, 4, 0};
        auto faces = std::make_shared<const std::vector<int>>(prism);
        auto convex = std::make_shared<fcl::Convexd>(verts, 6, faces);
        return hits(convex, fcl::Matrix3d::Identity(), fcl::Vector3d::Zero());
    }

    bool move_free(const fcl::Vector3d &a, const fcl::Vector3d &b) const
    {
        fcl::Vector3d down(0, 0, cable);
        return !capsule_hits(a, b, r_quad) && !capsule_hits(a - down, b - down, r_load) &&
               !sheet_hits(a, b);
    }
};

// ------------------------------------------------------------------ motion validators
// The validators count their calls and remember the pairs they were asked about, without a
// clock per call (a clock read costs about as much as an exact grid check). The time per check
// is measured afterwards by replaying those pairs in one timed loop (replay()).
using Pair = std::pair<const ob::State *, const ob::State *>;

class RecordingValidator : public ob::MotionValidator
{
public:
    RecordingValidator(const ob::SpaceInformationPtr &si, std::function<bool(const ob::State *, const ob::State *)> check)
      : ob::MotionValidator(si), check_(std::move(check))
    {
    }

    bool checkMotion(const ob::State *s1, const ob::State *s2) const override
    {
        pairs_.emplace_back(s1, s2);
        bool ok = check_(s1, s2);
        (ok ? valid_ : invalid_)++;
        return ok;
    }

    bool checkMotion(const ob::State *, const ob::State *, std::pair<ob::State *, double> &) const override
    {
        throw std::runtime_error("not used by PRM");
    }

    // seconds for all recorded checks, run again in one loop; `verdicts` counts the valid ones
    double replay(size_t count, size_t &verdicts) const
    {
        verdicts = 0;
        auto t0 = Clock::now();
        for (size_t i = 0; i < count; ++i)
            verdicts += check_(pairs_[i].first, pairs_[i].second) ? 1 : 0;
        return seconds(t0, Clock::now());
    }

    mutable std::vector<Pair> pairs_;

private:
    std::function<bool(const ob::State *, const ob::State *)> check_;
};

static const double *values(const ob::State *s)
{
    return s->as<ob::RealVectorStateSpace::StateType>()->values;
}

// ------------------------------------------------------------------ PRM fed with samples
class FedPRM : public og::PRM
{
public:
    explicit FedPRM(const ob::SpaceInformationPtr &si) : og::PRM(si)
    {
    }

    void useRadius(double radius)
    {
        setConnectionStrategy([this, radius](const Vertex v) -> const std::vector<Vertex> & {
            neighbours_.clear();
            nn_->nearestR(v, radius, neighbours_);
            return neighbours_;
        });
    }

    Vertex add(ob::State *state)
    {
        return addMilestone(state);
    }

    bool connected(Vertex a, Vertex b)
    {
        return sameComponent(a, b);
    }

    ob::PathPtr path(Vertex a, Vertex b)
    {
        return constructSolution(a, b);
    }

private:
    std::vector<Vertex> neighbours_;
};

int main(int argc, char **argv)
{
    if (argc != 3)
    {
        std::cerr << "usage: ompl_harness indoor-exact|indoor-discrete|urban DIR\n";
        return 2;
    }
    ompl::msg::setLogLevel(ompl::msg::LOG_WARN);
    const std::string mode = argv[1], dir = argv[2];
    try
    {
        auto p = read_params(dir + "/params.txt");
        const int dim = static_cast<int>(p.at("dim")[0]);
        const size_t n = static_cast<size_t>(p.at("n")[0]);
        const double radius = p.at("radius")[0];
        auto nodes = read_array<double>(dir + "/nodes.f64", n * dim);

        auto space = std::make_shared<ob::RealVectorStateSpace>(dim);
        ob::RealVectorBounds bounds(dim);
        for (int k = 0; k < dim; ++k)
        {
            bounds.setLow(k, p.at("low")[k]);
            bounds.setHigh(k, p.at("high")[k]);
        }
        space->setBounds(bounds);
        auto si = std::make_shared<ob::SpaceInformation>(space);

        Grid grid{};
        Scene scene{};
        std::shared_ptr<RecordingValidator> recording;
        if (mode.rfind("indoor", 0) == 0)
        {
            grid.rows = static_cast<int>(p.at("rows")[0]);
            grid.cols = static_cast<int>(p.at("cols")[0]);
            grid.ox = p.at("origin")[0];
            grid.oy = p.at("origin")[1];
            grid.res = p.at("resolution")[0];
            grid.occ = read_array<uint8_t>(dir + "/occ.u8", static_cast<size_t>(grid.rows) * grid.cols);
            grid.clearance =
                read_array<double>(dir + "/clearance.f64", static_cast<size_t>(grid.rows) * grid.cols);
            const Grid *g = &grid;
            si->setStateValidityChecker([g](const ob::State *s) {
                const double *v = s->as<ob::RealVectorStateSpace::StateType>()->values;
                return g->cell_free(v[0], v[1]);
            });
            if (mode == "indoor-exact")
            {
                recording = std::make_shared<RecordingValidator>(si, [g](const ob::State *sa, const ob::State *sb) {
                    const double *a = values(sa), *b = values(sb);
                    return g->segment_free(a[0], a[1], b[0], b[1]);
                });
                si->setMotionValidator(recording);
            }
            else
                si->setStateValidityCheckingResolution(p.at("step")[0]);
        }
        else if (mode == "urban")
        {
            const size_t nv = static_cast<size_t>(p.at("nv")[0]), nf = static_cast<size_t>(p.at("nf")[0]);
            auto vx = read_array<double>(dir + "/vertices.f64", nv * 3);
            auto fx = read_array<int32_t>(dir + "/faces.i32", nf * 3);
            std::vector<fcl::Vector3d> verts(nv);
            for (size_t i = 0; i < nv; ++i)
                verts[i] = fcl::Vector3d(vx[3 * i], vx[3 * i + 1], vx[3 * i + 2]);
            std::vector<fcl::Triangle> tris(nf);
            for (size_t i = 0; i < nf; ++i)
                tris[i] = fcl::Triangle(fx[3 * i], fx[3 * i + 1], fx[3 * i + 2]);
            auto model = std::make_shared<fcl::BVHModel<fcl::OBBRSSd>>();
            model->beginModel(static_cast<int>(nf), static_cast<int>(nv));
            model->addSubModel(verts, tris);
            model->endModel();
            scene.scene = std::make_shared<fcl::CollisionObjectd>(model, fcl::Transform3d::Identity());
            scene.r_quad = p.at("r_quad")[0];
            scene.r_load = p.at("r_load")[0];
            scene.r_cable = p.at("r_cable")[0];
            scene.cable = p.at("cable_length")[0];
            si->setStateValidityChecker([](const ob::State *) { return true; });  // fed states are valid
            const Scene *sc = &scene;
            recording = std::make_shared<RecordingValidator>(si, [sc](const ob::State *sa, const ob::State *sb) {
                const double *a = values(sa), *b = values(sb);
                return sc->move_free(fcl::Vector3d(a[0], a[1], a[2]), fcl::Vector3d(b[0], b[1], b[2]));
            });
            si->setMotionValidator(recording);
        }
        else
            throw std::runtime_error("unknown mode " + mode);
        si->setup();
        if (mode == "indoor-discrete")
        {
            ob::MotionValidatorPtr stock = si->getMotionValidator();  // DiscreteMotionValidator
            recording = std::make_shared<RecordingValidator>(
                si, [stock](const ob::State *a, const ob::State *b) { return stock->checkMotion(a, b); });
            si->setMotionValidator(recording);
        }

        auto make_state = [&](const double *v) {
            ob::State *s = si->allocState();
            for (int k = 0; k < dim; ++k)
                s->as<ob::RealVectorStateSpace::StateType>()->values[k] = v[k];
            return s;
        };
        auto pdef = std::make_shared<ob::ProblemDefinition>(si);
        ob::State *st = make_state(p.at("start").data()), *gl = make_state(p.at("goal").data());
        pdef->setStartAndGoalStates(st, gl);
        FedPRM prm(si);
        prm.setProblemDefinition(pdef);
        prm.useRadius(radius);
        prm.setup();

        auto t0 = Clock::now();
        for (size_t i = 0; i < n; ++i)
            prm.add(make_state(&nodes[i * dim]));
        auto t1 = Clock::now();
        size_t build_checks = recording->getValidMotionCount() + recording->getInvalidMotionCount();
        size_t edges = prm.edgeCount();
        auto vs = prm.add(si->cloneState(st));
        auto vg = prm.add(si->cloneState(gl));
        double length = -1.0;
        if (prm.connected(vs, vg))
        {
            auto path = prm.path(vs, vg);
            length = std::static_pointer_cast<og::PathGeometric>(path)->length();
        }
        auto t2 = Clock::now();
        size_t replay_valid = 0;
        double build_check_s = recording->replay(build_checks, replay_valid);
        if (replay_valid != edges)
            throw std::runtime_error("replayed checks disagree with the roadmap's edges");
        std::printf("{\"mode\": \"%s\", \"nodes\": %zu, \"build_s\": %.6f, \"query_s\": %.6f, "
                    "\"checks\": %zu, \"check_s\": %.6f, \"edges\": %zu, \"length\": %.6f}\n",
                    mode.c_str(), n, seconds(t0, t1), seconds(t1, t2), build_checks, build_check_s,
                    edges, length);
        si->freeState(st);
        si->freeState(gl);
    }
    catch (const std::exception &e)
    {
        std::cerr << "ompl_harness: " << e.what() << "\n";
        return 1;
    }
    return 0;
}
