# Fortran unit tests: one plain program per module, `error stop 1` on failure. The force
# tests build their scenes and call the force loop through forces_helper.f90.
foreach t : ['test_cells', 'test_contact', 'test_history', 'test_rsa']
  exe = executable(t, [t + '.f90'] + (t in ['test_contact', 'test_history'] ? ['forces_helper.f90'] : []),
    link_with: core_lib,
    dependencies: omp_dep,
    build_by_default: false,
  )
  test(t, exe, suite: 'fortran')
endforeach
