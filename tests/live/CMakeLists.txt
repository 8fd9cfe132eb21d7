vbl_add_test(vbl_live_tests SOURCES live_test.cc DEPS vbl_live vbl_fixtures)
