from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'parabot_model'
here = os.path.dirname(os.path.abspath(__file__))
# The robot description lives at the repository's top level (config/); install it with the
# package so that installed code finds share/parabot_model/config/parabot.yaml.
repo_config = os.path.relpath(os.path.join(here, '..', '..', '..', 'config'), here)

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob(os.path.join(repo_config, '*.yaml'))),
        ('share/' + package_name + '/urdf', glob('urdf/*.urdf')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='parabot maintainers',
    maintainer_email='maintainers@parabot.dev',
    description='Model of the parabot parallelogram arm (pure Python).',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={'console_scripts': [
        'parabot_urdf = parabot_model.urdf:main',
        'parabot_inertia = parabot_model.inertia:main',
        'parabot_sizing = parabot_model.sizing.__main__:main',
    ]},
)
