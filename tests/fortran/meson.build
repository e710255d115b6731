# Fortran unit tests: one plain program per module, `error stop 1` on failure.
foreach t : ['test_cells', 'test_contact', 'test_rsa']
  exe = executable(t, t + '.f90',
    link_with: core_lib,
    dependencies: omp_dep,
    build_by_default: false,
  )
  test(t, exe, suite: 'fortran')
endforeach
