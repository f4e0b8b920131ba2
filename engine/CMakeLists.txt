add_library(plateau_engine
  src/mesh.cpp
  src/curve.cpp
  src/surface.cpp
  src/model.cpp
  src/energy/ecvt_stencil.cpp
  src/energy/objective.cpp
  src/energy/constraints.cpp
  src/energy/piece_volumes.cpp
  src/energy/terms/term.cpp
  src/energy/terms/term_sum.cpp
  src/energy/terms/ecvt_term.cpp
  src/energy/terms/area_term.cpp
  src/energy/terms/volume_term.cpp
  src/energy/terms/body_volume_term.cpp
  src/energy/terms/boundary_spacing_term.cpp
  src/energy/terms/cable_length_term.cpp
  src/remesh/flips.cpp
  src/remesh/density.cpp
  src/remesh/bridge.cpp
  src/remesh/contact_closure.cpp
  src/optim/lbfgs.cpp
  src/optim/preconditioner.cpp
  src/solver.cpp
  src/warm_start.cpp
  src/process.cpp
  src/solve.cpp
  src/polish.cpp
  src/stability.cpp
  src/forces.cpp
  src/io.cpp
  src/quality.cpp
  src/initial/delaunay2d.cpp
  src/initial/sampling.cpp
  src/initial/initial.cpp
  src/initial/cluster.cpp
  src/initial/free_boundary.cpp
)
add_library(plateau::engine ALIAS plateau_engine)
target_include_directories(plateau_engine PUBLIC include PRIVATE src)
target_link_libraries(plateau_engine
  PUBLIC Eigen3::Eigen
  PRIVATE plateau_warnings OpenMP::OpenMP_CXX Spectra::Spectra)
target_compile_definitions(plateau_engine PRIVATE _USE_MATH_DEFINES)
