"""my_lab_controllers: a lab's own controller on robot_control, with its bags as tests."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'my_lab_controllers'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='my lab',
    maintainer_email='lab@example.com',
    description='A controller subclass on robot_control and its recorded runs as tests',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={'console_scripts': [
        'friction_pd_controller = my_lab_controllers.node:main']},
)
